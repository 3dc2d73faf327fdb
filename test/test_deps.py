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


IN_A_TEST = textwrap.dedent("""
    from deps import missing

    def test_needs_a_build_step():
        missing("the widget is not built", "run make widget")
""")


@pytest.mark.parametrize("ci,outcome", [("", "skipped"), ("false", "skipped"), ("true", "failed")])
def test_anything_else_missing_follows_the_same_rule(pytester, monkeypatch, ci, outcome):
    """deps.missing: the one verdict for an absent build step or entry, inside a test."""
    import deps

    pytester.syspathinsert(str(__import__("pathlib").Path(deps.__file__).parent))
    monkeypatch.setenv("CI", ci)
    pytester.makepyfile(test_needs_widget=IN_A_TEST)
    res = pytester.runpytest_inprocess("-p", "no:cacheprovider", "-rs")
    res.assert_outcomes(**{outcome: 1})
    res.stdout.fnmatch_lines(["*the widget is not built*run make widget*"])


def test_no_test_reads_ci_or_skips_on_an_import_by_itself():
    """The rule is written once: no other test file reads CI or calls importorskip."""
    import pathlib

    here = pathlib.Path(__file__).resolve().parent
    offenders = []
    for path in sorted(here.rglob("*.py")):
        if path.name in ("deps.py", "test_deps.py"):
            continue
        text = path.read_text()
        for needle in (
            "importorskip(",
            "environ.get('CI'",
            'environ.get("CI"',
            "environ['CI']",
            'environ["CI"]',
            "HAVE_NUMBA, reason",
        ):
            if needle in text:
                offenders.append(f"{path.relative_to(here)}: {needle}")
    assert not offenders, offenders
