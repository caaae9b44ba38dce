"""Rules of the suite itself: what keeps ``pytest -m "not slow"`` the minute-long inner loop."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
SPAWNING = ("run", "Popen", "check_output", "call", "check_call")


def _spawning_tests(path: Path) -> list[str]:
    """The tests of a file that start a process (subprocess directly, through a helper of the file or
    through a fixture of the file that does) and are not marked slow."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}

    def spawns(node: ast.AST, seen: frozenset[str] = frozenset()) -> bool:
        for sub in ast.walk(node):
            if isinstance(sub, ast.Attribute) and getattr(sub.value, "id", "") == "subprocess" and sub.attr in SPAWNING:
                return True
            if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Name) and sub.func.id not in seen:
                helper = functions.get(sub.func.id)
                if helper is not None and not helper.name.startswith("test_") and spawns(helper, seen | {helper.name}):
                    return True
        return False

    module_slow = any(
        isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "pytestmark" for t in n.targets)
        and "slow" in ast.unparse(n.value)
        for n in tree.body
    )  # fmt: skip

    def marked_slow(node: ast.FunctionDef) -> bool:
        return module_slow or any("slow" in ast.unparse(d) for d in node.decorator_list)

    fixtures = {
        name
        for name, f in functions.items()
        if any("fixture" in ast.unparse(d) for d in f.decorator_list) and spawns(f)
    }
    found = []
    for name, f in functions.items():
        uses = {a.arg for a in f.args.args} & fixtures
        if name.startswith("test_") and not marked_slow(f) and (spawns(f) or uses):
            found.append(f"{path.name}:{f.lineno} {name}")
    return found


def test_every_test_that_starts_a_process_is_marked_slow():
    unmarked = [entry for path in sorted(TESTS.glob("test_*.py")) for entry in _spawning_tests(path)]
    assert not unmarked, "start a process but are not marked slow: " + ", ".join(unmarked)


def test_the_scan_finds_an_unmarked_spawning_test(tmp_path):
    sample = tmp_path / "test_sample.py"
    sample.write_text(
        "import subprocess\nimport pytest\n\n"
        "def _helper():\n    return subprocess.run(['true'])\n\n"
        "def test_spawns():\n    _helper()\n\n"
        "@pytest.mark.slow\ndef test_marked():\n    _helper()\n\n"
        "def test_pure():\n    assert 1\n"
    )
    assert _spawning_tests(sample) == ["test_sample.py:7 test_spawns"]


@pytest.mark.slow
def test_the_wait_helpers_fail_instead_of_returning_quietly():
    from tests.test_training import _wait_for

    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        with pytest.raises(pytest.fail.Exception, match="did not come within 0.2 s"):
            _wait_for(lambda: False, proc, timeout=0.2)
    finally:
        proc.kill()
        proc.wait()
    with pytest.raises(pytest.fail.Exception, match="exited .status -9. before the awaited state"):
        _wait_for(lambda: False, proc, timeout=5)
