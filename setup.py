"""Build the native step-map library (plain C, loaded with ctypes by rollover.native)."""
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "rollover._native",
            sources=["src/rollover/native/rollover_native.c"],
            include_dirs=["src/rollover/native"],
            extra_compile_args=["-O3", "-std=c11", "-fno-math-errno"],
            libraries=["m", "pthread"],
            py_limited_api=False,
        )
    ]
)
