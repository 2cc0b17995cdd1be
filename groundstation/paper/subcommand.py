"""Run another `groundstation` command in-process and keep what it printed.

The paper's loop figures and flight are exactly what `tune` and `fly --fast` produce, so
they are run, not re-implemented: the numbers in the report are the commands' own.
"""

from __future__ import annotations

import contextlib
import io
import json
from typing import Any

from groundstation.errors import InputError


def run_json(*argv: str) -> Any:
    """`groundstation ARGV...` (a command printing one JSON document); its parsed output."""
    from groundstation import cli  # here: cli imports this package's command to list it

    out, err = io.StringIO(), io.StringIO()  # `fly`'s live status line is no report's business
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    if code != 0:
        last = err.getvalue().strip().splitlines()[-1:] or [f"exit status {code}"]
        raise InputError(f"groundstation {' '.join(argv)}: {last[0]}")
    return json.loads(out.getvalue())
