"""In-tree PEP 517 build backend of the `atrs` Python package (pyproject.toml).

``pip install .`` and ``python3 -m build --wheel`` call ``build_wheel``: it builds the CMake
targets atrs_python and atrs_python_files (the extension atrs._atrs and the package's Python files,
stubs and shipped policies, assembled in <build dir>/python/atrs/) and packs that directory into a
wheel. Nothing is downloaded: the backend needs no Python package beyond the standard library, and
the extension links the system's LibTorch, oneTBB, Eigen and pybind11 (Debian packages, installed
by scripts/setup.sh). A missing package stops the build with its name.

The build directory is ``build/`` in the source tree (the one scripts/build.sh and scripts/test.sh
use, so that a built tree installs in seconds), or ``$ATRS_BUILD_DIR``, or the config setting
``build-dir`` (``pip install . --config-settings build-dir=../atrs-build``). A fresh directory is
configured with benchmarks and tests off.
"""
from __future__ import annotations

import base64
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile

NAME = "atrs"
VERSION = "0.1.0"
SUMMARY = "Long-horizon quadrotor trajectory optimization with learned re-splitting (consensus ADMM)"
SOURCE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

# Debian packages the extension needs to build (scripts/setup.sh installs them all).
SYSTEM_PACKAGES = [
    "cmake", "g++", "make", "pkg-config", "python3-dev", "pybind11-dev", "python3-numpy", "libtorch-dev",
    "libopenblas-dev", "libeigen3-dev", "libtbb-dev", "nlohmann-json3-dev", "libspdlog-dev", "libfmt-dev",
    "libnoise-dev", "libcli11-dev", "libopenmpi-dev", "libgloo-dev",
]


class BuildError(RuntimeError):
    pass


def _missing_packages():
    if shutil.which("dpkg-query") is None:
        return []  # not Debian: CMake reports what it cannot find
    missing = []
    for p in SYSTEM_PACKAGES:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Status}", p], capture_output=True, text=True)
        if "install ok installed" not in out.stdout:
            missing.append(p)
    return missing


def _build_dir(config_settings):
    d = (config_settings or {}).get("build-dir") or os.environ.get("ATRS_BUILD_DIR") or os.path.join(SOURCE, "build")
    return os.path.abspath(d)


def _run(cmd):
    print("atrs build:", " ".join(cmd), file=sys.stderr, flush=True)
    r = subprocess.run(cmd, stdout=sys.stderr, stderr=sys.stderr)
    if r.returncode != 0:
        raise BuildError(f"atrs build: '{' '.join(cmd)}' failed with exit code {r.returncode} (output above)")


def _cached_python(build):
    cache = os.path.join(build, "CMakeCache.txt")
    if not os.path.exists(cache):
        return None
    with open(cache) as f:
        for line in f:
            if line.startswith("Python3_EXECUTABLE:"):
                return line.split("=", 1)[1].strip()
    return ""


def _python_version(exe):
    out = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], capture_output=True,
                         text=True)
    return out.stdout.strip()


def _build_package(config_settings):
    missing = _missing_packages()
    if missing:
        raise BuildError("atrs build: missing Debian packages: " + " ".join(missing) +
                         ". Install them with scripts/setup.sh (or apt-get install " + " ".join(missing) + ").")
    build = _build_dir(config_settings)
    here = "%d.%d" % sys.version_info[:2]
    cached = _cached_python(build)
    if cached is None:
        base = getattr(sys, "_base_executable", sys.executable)
        _run(["cmake", "-S", SOURCE, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DATRS_BUILD_TESTS=OFF",
              "-DATRS_BUILD_BENCHMARKS=OFF", "-DPython3_EXECUTABLE=" + base])
    elif cached and _python_version(cached) != here:
        raise BuildError(f"atrs build: {build} is configured for Python {_python_version(cached)} ({cached}), "
                         f"not this interpreter's {here}; set ATRS_BUILD_DIR to a new directory")
    jobs = str(os.cpu_count() or 2)
    _run(["cmake", "--build", build, "--target", "atrs_python", "atrs_python_files", "-j", jobs])
    pkg = os.path.join(build, "python", NAME)
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    if not os.path.exists(os.path.join(pkg, "_atrs" + suffix)):
        raise BuildError(f"atrs build: {pkg} has no _atrs{suffix} (the extension for this interpreter)")
    return pkg


def _tag():
    impl = "cp%d%d" % sys.version_info[:2]
    plat = sysconfig.get_platform().replace("-", "_").replace(".", "_")
    return f"{impl}-{impl}-{plat}"


def _metadata():
    readme = os.path.join(SOURCE, "README.md")
    lines = [f"Metadata-Version: 2.1", f"Name: {NAME}", f"Version: {VERSION}", f"Summary: {SUMMARY}",
             "Requires-Python: >=3.9", "Requires-Dist: numpy", "Description-Content-Type: text/markdown", ""]
    text = "\n".join(lines)
    if os.path.exists(readme):
        with open(readme) as f:
            text += "\n" + f.read()
    return text


def _wheel_text(tag):
    return f"Wheel-Version: 1.0\nGenerator: atrs_build {VERSION}\nRoot-Is-Purelib: false\nTag: {tag}\n"


def _record_line(arc, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{arc},sha256={digest},{len(data)}"


def _write_wheel(wheel_directory, files):
    """files: list of (archive name, bytes). Returns the wheel's file name."""
    tag = _tag()
    dist = f"{NAME}-{VERSION}.dist-info"
    files = list(files) + [(f"{dist}/METADATA", _metadata().encode()), (f"{dist}/WHEEL", _wheel_text(tag).encode()),
                           (f"{dist}/top_level.txt", b"atrs\n")]
    record = [_record_line(a, d) for a, d in files] + [f"{dist}/RECORD,,"]
    files.append((f"{dist}/RECORD", ("\n".join(record) + "\n").encode()))
    name = f"{NAME}-{VERSION}-{tag}.whl"
    os.makedirs(wheel_directory, exist_ok=True)
    with zipfile.ZipFile(os.path.join(wheel_directory, name), "w", zipfile.ZIP_DEFLATED) as z:
        for arc, data in files:
            info = zipfile.ZipInfo(arc, date_time=(2026, 1, 1, 0, 0, 0))
            info.external_attr = (0o755 if arc.endswith(".so") else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
    return name


def _package_files(pkg):
    out = []
    for root, dirs, names in os.walk(pkg):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for n in sorted(names):
            if n.endswith((".pyc", ".pyo")):
                continue
            path = os.path.join(root, n)
            arc = os.path.join(NAME, os.path.relpath(path, pkg)).replace(os.sep, "/")
            with open(path, "rb") as f:
                out.append((arc, f.read()))
    return out


# PEP 517 hooks -----------------------------------------------------------------------------------

def get_requires_for_build_wheel(config_settings=None):
    return []


def get_requires_for_build_editable(config_settings=None):
    return []


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    dist = f"{NAME}-{VERSION}.dist-info"
    os.makedirs(os.path.join(metadata_directory, dist), exist_ok=True)
    with open(os.path.join(metadata_directory, dist, "METADATA"), "w") as f:
        f.write(_metadata())
    return dist


prepare_metadata_for_build_editable = prepare_metadata_for_build_wheel


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    pkg = _build_package(config_settings)
    return _write_wheel(wheel_directory, _package_files(pkg))


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    """PEP 660: a wheel whose .pth file puts <build dir>/python on sys.path (rebuild with CMake)."""
    pkg = _build_package(config_settings)
    return _write_wheel(wheel_directory, [("atrs_editable.pth", (os.path.dirname(pkg) + "\n").encode())])
