"""The SR worker process: ``python -m sreinforce.distill.worker``, started by :class:`Fitter`.

It reads pickled lists of fit requests on stdin and answers each with ``("ok", results)`` or
``("error", traceback)`` on stdout, until EOF or until the trainer is gone. Stateless: a
result depends on its request only.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import traceback

from sreinforce.distill.fitter import fit_one


def main() -> None:
    """Serve pickled request lists from stdin until EOF; anything printed goes to stderr."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent checkpoints, then closes us
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    import pyoperon  # noqa: F401  - pay the imports while the parent trains its first steps

    import sreinforce.symbolic.regressor  # noqa: F401
    while True:
        try:
            requests = pickle.load(sys.stdin.buffer)
        except EOFError:
            return
        try:
            reply = ("ok", [fit_one(r) for r in requests])
        except Exception:  # report to the parent, which raises
            reply = ("error", traceback.format_exc())
        try:
            pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
            out.flush()
        except BrokenPipeError:  # the trainer is gone (killed): nothing to answer
            return


if __name__ == "__main__":
    main()
