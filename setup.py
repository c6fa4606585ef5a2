"""The one compiled extension, dobac_pin.sim._native (the fused tick's loop in C++).

Everything else is in pyproject.toml. The extension is built against the headers and
libraries the ``pin`` wheel ships (its cmeel prefix: Pinocchio, Boost) and Eigen's headers
(``cmeel-eigen``), both build requirements. It is optional: where it cannot be built (no
C++ compiler), the package installs without it and every run takes the same path in
Python and numba, with the same numbers (dobac_pin.sim.native says why it is off).
"""

from __future__ import annotations

import importlib.util
import sysconfig
from pathlib import Path

from setuptools import Extension, setup


def cmeel_prefix() -> Path | None:
    """The cmeel prefix of the installed ``pin`` wheel (…/site-packages/cmeel.prefix),
    found from where its ``pinocchio`` package lives, or None without one."""
    spec = importlib.util.find_spec("pinocchio")
    if spec is None or spec.origin is None:
        return None
    for parent in Path(spec.origin).resolve().parents:
        if parent.name == "cmeel.prefix":
            return parent
    return None


def native_extension() -> list[Extension]:
    prefix = cmeel_prefix()
    if prefix is None:
        return []
    python = "boost_python{}{}".format(*sysconfig.get_python_version().split("."))
    return [
        Extension(
            "dobac_pin.sim._native",
            ["dobac_pin/sim/_native.cpp"],
            include_dirs=[str(prefix / "include"), str(prefix / "include" / "eigen3")],
            library_dirs=[str(prefix / "lib")],
            libraries=["pinocchio_default", python],
            # Found at run time among the libraries `import pinocchio` loaded; in a wheel
            # install also beside the package, in site-packages/cmeel.prefix/lib.
            runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib"],
            # Pinocchio's own compile definitions (its CMake targets export them): Boost's
            # MPL limits its joint variant needs, and its explicitly instantiated algorithms
            # (crba, aba, nonLinearEffects from libpinocchio_default, not compiled here).
            define_macros=[
                ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
                ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
            ],
            # No FMA contraction, no fast math: the loop only moves numbers between the
            # compiled parts, and must not change one bit of them.
            extra_compile_args=["-std=c++17", "-O2", "-ffp-contract=off", "-w"],
            optional=True,
        )
    ]


setup(ext_modules=native_extension())
