"""``bones view FILE``: the file live in a browser (a local server and a three.js page)."""

from __future__ import annotations

import argparse
import errno
import sys
import threading

from bones.cli.common import add_file_argument, read_options

DEFAULT_PORT = 8765


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", description="Serve a page on 127.0.0.1 that plays the file (bones' glTF "
        "export of it, in three.js): clips with crossfade, play/pause/scrub/speed, the "
        "skeleton with bone names on hover, onion skin, an orbit camera (2D files "
        "orthographic). The page reloads when the file changes on disk. Ctrl+C stops.")
    add_file_argument(p)
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"the port on 127.0.0.1 (default {DEFAULT_PORT}; 0: any free port)")
    p.add_argument("--open", action="store_true", help="open the page in the web browser")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from bones.view.server import ViewServer

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be 0..65535, got {args.port}")
    try:
        server = ViewServer(args.file, args.port, **read_options(args))
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise ValueError(f"port {args.port} on 127.0.0.1 is in use (choose another "
                             "with --port, or --port 0 for any free one)") from None
        raise
    try:
        print(f"bones view: {args.file} at {server.url} (Ctrl+C stops)", file=sys.stderr,
              flush=True)
        # the file loads while the page loads three.js (its first /state waits for it)
        threading.Thread(target=_first_load, args=(server, args.file), daemon=True).start()
        if args.open:
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        print("bones view: stopped", file=sys.stderr)
    finally:
        server.server_close()
    return 0


def _first_load(server, file: str) -> None:
    """Read the file once and say on the terminal if it does not load."""
    _, _, error = server.watched.current()
    if error:
        print(f"bones view: {file}: {error} (the page shows it until the file loads)",
              file=sys.stderr, flush=True)
