#!/usr/bin/python3
"""The package as a user installs it (run by CTest: python_install).

  test_install.py SOURCE_DIR BUILD_DIR

- `pip install --no-index SOURCE_DIR` into a fresh `python3 -m venv --system-site-packages`
  (no index: nothing may be downloaded), then, from outside the source tree, the README's first
  line of use prints True and `atrs` comes from the venv, not from the build tree;
- `python3 -m build --wheel` (Debian's python3-build) gives a wheel holding the extension, the
  stubs and the shipped policies;
- every public class, function and method has a docstring, and help(atrs.Planner) gives units;
- the README's Python section type-checks with mypy against the installed stubs (when mypy is
  installed, as scripts/setup.sh does);
- a missing system package stops the build with its name and scripts/setup.sh.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

source, build = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
env = dict(os.environ, ATRS_BUILD_DIR=build, PIP_DISABLE_PIP_VERSION_CHECK="1", PYTHONPATH="")


def run(cmd, cwd=None):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, (cmd, r.stdout[-3000:], r.stderr[-3000:])
    return r.stdout


with tempfile.TemporaryDirectory() as tmp:
    venv = os.path.join(tmp, "venv")
    run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", venv])
    py = os.path.join(venv, "bin", "python")
    run([py, "-m", "pip", "install", "--no-index", source], cwd=tmp)
    short = os.path.join(source, "data", "problems", "perlin_0.2_short.json")
    out = run([py, "-c", f"import atrs; print(atrs.solve(atrs.load_problem_set({short!r})[0]).success)"], cwd=tmp)
    assert out.strip() == "True", out
    where = run([py, "-c", "import atrs; print(atrs.__file__); print(atrs.shipped_policy())"], cwd=tmp).split()
    assert all(w.startswith(venv) for w in where), where

    # Docstrings: every public name, and the methods and properties of every class.
    check = r'''
import inspect, pydoc, atrs
missing = []
for name in atrs.__all__:
    obj = getattr(atrs, name)
    if not (inspect.isclass(obj) or callable(obj)):
        continue
    if not (obj.__doc__ or "").strip():
        missing.append(name)
    if inspect.isclass(obj):
        for attr, member in vars(obj).items():
            if attr.startswith("_") or not (callable(member) or isinstance(member, property) or
                                            type(member).__name__ == "property"):
                continue
            if not (getattr(member, "__doc__", "") or "").strip():
                missing.append(name + "." + attr)
print("MISSING", missing)
text = pydoc.render_doc(atrs.Planner)
print("UNITS", all(u in text for u in ("ms", "threads", "(m")))
'''
    out = run([py, "-c", check], cwd=tmp)
    assert "MISSING []" in out, out
    assert "UNITS True" in out, out

    # The README's Python section, type-checked against the installed package's stubs.
    if shutil.which("mypy"):
        readme = open(os.path.join(source, "README.md")).read()
        section = readme[readme.index("### Python\n"):]
        section = section[:re.search(r"\n#{2,3} ", section[1:]).start() + 1]
        blocks = re.findall(r"```python\n(.*?)```", section, re.S)
        assert blocks, "README: no Python example in the Python section"
        snippet = os.path.join(tmp, "readme_example.py")
        with open(snippet, "w") as f:
            f.write("\n".join(blocks))
        r = subprocess.run(["mypy", "--python-executable", py, "--no-incremental", "--cache-dir", os.path.join(tmp, "mc"),
                            snippet], env=env, capture_output=True, text=True, cwd=tmp)
        assert r.returncode == 0, r.stdout + r.stderr
        print("README example: " + r.stdout.strip())
    else:
        print("mypy not installed: the README example was not type-checked")

    # A wheel with python3 -m build.
    if subprocess.run(["/usr/bin/python3", "-c", "import build"], capture_output=True).returncode == 0:
        run(["/usr/bin/python3", "-m", "build", "--wheel", "--outdir", os.path.join(tmp, "dist"), source], cwd=tmp)
        wheels = os.listdir(os.path.join(tmp, "dist"))
        assert len(wheels) == 1 and wheels[0].startswith("atrs-"), wheels
        names = zipfile.ZipFile(os.path.join(tmp, "dist", wheels[0])).namelist()
        for want in ("atrs/__init__.py", "atrs/_atrs.pyi", "atrs/py.typed", "atrs/models/atrs_policy.pt"):
            assert want in names, (want, names)
        assert any(re.match(r"atrs/_atrs\..*\.so$", n) for n in names), names

    # A missing system package: the build stops naming it and scripts/setup.sh.
    sys.path.insert(0, os.path.join(source, "python", "build_backend"))
    import atrs_build  # noqa: E402

    atrs_build.SYSTEM_PACKAGES = atrs_build.SYSTEM_PACKAGES + ["atrs-no-such-package"]
    try:
        atrs_build.build_wheel(os.path.join(tmp, "never"))
    except atrs_build.BuildError as e:
        assert "atrs-no-such-package" in str(e) and "scripts/setup.sh" in str(e), str(e)
    else:
        raise AssertionError("no BuildError for a missing package")
    assert not os.path.exists(os.path.join(tmp, "never"))
print("python install: all checks passed")
