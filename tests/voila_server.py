"""Voilà for the browser test, with jupyter_client's sends on an asyncio socket re-armed.

Run as ``python tests/voila_server.py NOTEBOOK_DIR [voila options]``; it starts Voilà exactly as
``python -m voila`` does, after one change in the Voilà process: a message that
``jupyter_client.session.Session.send`` sends on a ``zmq.asyncio`` socket is followed by reading
the socket's ``EVENTS`` through that asyncio socket.

Why: ``Session.send`` sends on a synchronous shadow of an asyncio socket, so pyzmq's asyncio
layer never sees the send.  A ZMQ socket signals readiness on an edge-triggered descriptor, and a
send also consumes that edge.  While Voilà runs a cell, nbclient waits for the ``execute_reply``
on the shell socket, and its stand-in for an ipywidgets ``Output`` widget sends a ``comm_msg``
on that same socket for every output it captures.  When the reply arrives just before such a
send, the send consumes the edge, the waiting receive is never woken, and the page stays at
"Executing n of m" with the reply unread in the socket.  Reading ``EVENTS`` through the asyncio
socket is pyzmq's own way to re-check it: a message already there is delivered on the next loop
iteration.  Importing this module changes nothing; only :func:`main` applies the change.
"""

from __future__ import annotations

import sys

__all__ = ["rearm_after_send", "main"]


def rearm_after_send():
    """Make ``jupyter_client``'s ``Session.send`` re-check a ``zmq.asyncio`` socket after sending.

    Returns
    -------
    callable
        The original ``Session.send`` (already replaced when this returns).
    """
    import zmq
    import zmq.asyncio
    from jupyter_client.session import Session

    original = Session.send

    def send(self, stream, *args, **kwargs):
        msg = original(self, stream, *args, **kwargs)
        if isinstance(stream, zmq.asyncio.Socket) and not stream.closed:
            stream.get(zmq.EVENTS)   # wakes a pending receive if a message is already waiting
        return msg

    send.__doc__ = original.__doc__
    Session.send = send
    return original


def main(argv=None):
    """Start Voilà with ``argv`` (default ``sys.argv[1:]``) after :func:`rearm_after_send`.

    Parameters
    ----------
    argv : list of str, optional
        Voilà's command line without the program name.

    Returns
    -------
    int or None
        Voilà's exit status.
    """
    rearm_after_send()
    from voila.app import main as voila_main

    sys.argv = [sys.argv[0], *(sys.argv[1:] if argv is None else argv)]
    return voila_main()


if __name__ == "__main__":
    sys.exit(main())
