"""``imunoise serve``: the web service."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Any

from imunoise.errors import ImunoiseError

__all__ = ["add_parser"]


def _cmd_serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from imunoise.service.app import SETTINGS_ENV, create_app
        from imunoise.service.settings import Settings
    except ImportError as exc:  # pragma: no cover - the service dependencies are required
        raise ImunoiseError(f"serve: the web service needs its dependencies ({exc.name})") \
            from None
    for name in ("workers", "max_queue", "max_attempts", "processes"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ImunoiseError(f"--{name.replace('_', '-')}: must be >= 1, got {value}")
    for name in ("job_timeout", "max_upload_mb"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            raise ImunoiseError(f"--{name.replace('_', '-')}: must be >= 0, got {value}")
    if args.max_json_kb is not None and not args.max_json_kb > 0:
        raise ImunoiseError(f"--max-json-kb: must be > 0, got {args.max_json_kb}")
    settings = Settings.from_env(data_dir=args.data_dir, workers=args.workers,
                                 dask_scheduler=args.dask, max_queue=args.max_queue,
                                 job_timeout=args.job_timeout, max_attempts=args.max_attempts,
                                 max_upload_mb=args.max_upload_mb,
                                 max_json_kb=args.max_json_kb, processes=args.processes)
    settings = dataclasses.replace(settings, data_dir=settings.data_dir.resolve())
    where = (f"dask {settings.dask_scheduler}" if settings.dask_scheduler
             else f"{settings.workers} worker processes")
    print(f"imunoise: serving on http://{args.host}:{args.port} (data in "
          f"{settings.data_dir}, {settings.processes} server processes, jobs on {where})",
          file=sys.stderr, flush=True)
    if settings.processes == 1:
        uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="warning")
        return 0
    # N processes on one socket (uvicorn's supervisor restarts one that dies); each builds
    # its app with serve_app() from these settings, and one of them runs the jobs
    os.environ[SETTINGS_ENV] = json.dumps(settings.to_json())
    uvicorn.run("imunoise.service.app:serve_app", factory=True, workers=settings.processes,
                host=args.host, port=args.port, log_level="warning")
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``serve`` command to the subparsers ``sub``."""
    sv = sub.add_parser("serve", help="run the web service (HTTP API + report pages)",
                        description="Run the imunoise web service: upload recordings, get "
                                    "analyses, reports and Q over HTTP (OpenAPI at /docs).")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    sv.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    sv.add_argument("--data-dir", help="where uploads, results and the database live "
                                       "(default $IMUNOISE_DATA_DIR or ./imunoise-data)")
    sv.add_argument("--workers", type=int, help="analysis worker processes (default 2)")
    sv.add_argument("--dask", metavar="ADDRESS", help="run analyses on this dask.distributed "
                                                      "scheduler ($IMUNOISE_DASK_SCHEDULER)")
    sv.add_argument("--max-queue", type=int, help="jobs queued or running before uploads get "
                                                  "503 ($IMUNOISE_MAX_QUEUE, default 64)")
    sv.add_argument("--job-timeout", type=float, help="seconds before a local job is killed "
                                                      "($IMUNOISE_JOB_TIMEOUT, default 3600; 0 = "
                                                      "none)")
    sv.add_argument("--max-attempts", type=int, help="runs of a job across restarts "
                                                     "($IMUNOISE_MAX_ATTEMPTS, default 3)")
    sv.add_argument("--max-upload-mb", type=float, help="largest request body, MiB "
                                                        "($IMUNOISE_MAX_UPLOAD_MB, default 1024)")
    sv.add_argument("--max-json-kb", type=float, help="largest body of the other endpoints "
                                                      "(POST /process-noise), KiB "
                                                      "($IMUNOISE_MAX_JSON_KB, default 1024)")
    sv.add_argument("--processes", type=int,
                    help="server processes answering on the port; one of them runs the jobs "
                         "($IMUNOISE_PROCESSES, default: the number of CPUs, at most 4)")
    sv.set_defaults(func=_cmd_serve)
