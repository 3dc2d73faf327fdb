"""A missing test dependency skips outside CI and fails the run under CI (issue 12)."""
import textwrap

import pytest

MODULE = textwrap.dedent("""
    from deps import require
    require("soft_gripper_no_such_module")

    def test_never_runs():
        pass
""")


@pytest.mark.parametrize("ci,outcome", [("", "skipped"), ("true", "errors"), ("1", "errors")])
def test_missing_dependency_is_a_skip_only_outside_ci(pytester, monkeypatch, ci, outcome):
    import deps
    pytester.syspathinsert(str(__import__("pathlib").Path(deps.__file__).parent))
    monkeypatch.setenv("CI", ci)
    pytester.makepyfile(test_needs_missing=MODULE)
    res = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    res.assert_outcomes(**{outcome: 1})
    if outcome == "errors":
        res.stdout.fnmatch_lines(["*CI is set: a missing dependency fails the run*"])
