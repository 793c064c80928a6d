"""The rerun layer: observes a world and turns its arrays into rerun calls.

:class:`viz.logger.RerunLogger` is the observer; :mod:`viz.cli` opens run folders and
renders snapshots. Nothing in :mod:`embodied` imports this package.
"""

import os
import sys

#: rerun's log filter while this package imports it (rerun reads ``RUST_LOG`` once, on
#: import), unless the user sets ``RUST_LOG``: rerun's default, without the lines its
#: file writer and recording stream print when a recording file cannot be written, nor
#: the one its gRPC client prints when a viewer it streams to has gone. The run reports
#: both itself, in one line (:class:`viz.logger.RerunLogger`).
RERUN_LOG = ",".join(
    (
        "warn",
        "re_log_encoding::rrd::file_sink=off",
        "re_log_encoding::rrd::encoder=off",
        "re_sdk::recording_stream=off",
        "re_grpc_client::write=off",
    )
)

if "rerun_bindings" not in sys.modules and "RUST_LOG" not in os.environ:
    os.environ["RUST_LOG"] = RERUN_LOG
    try:
        import rerun_bindings  # noqa: F401
    finally:
        del os.environ["RUST_LOG"]
