"""The conftest's guard against CPython 3.11's spurious ``SystemError`` from ``ast.parse`` (gh-106905)."""

import ast

from hypothesis.internal import lambda_sources


def test_a_spurious_system_error_while_describing_a_lambda_is_retried(monkeypatch):
    real, calls = ast.parse, []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise SystemError("AST constructor recursion depth mismatch (before=90, after=65)")
        return real(*args, **kwargs)

    monkeypatch.setattr(ast, "parse", flaky)
    f = lambda x: x + 17  # noqa: E731 - a lambda is what Hypothesis describes
    assert lambda_sources.lambda_description(f) == "lambda x: x + 17"
    assert len(calls) >= 2
