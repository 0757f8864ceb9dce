"""The browser test's Voila launcher: a reply that arrives just before a send on the same asyncio socket is delivered."""

import asyncio
import time

import pytest

zmq = pytest.importorskip("zmq")
pytest.importorskip("jupyter_client")

from voila_server import rearm_after_send   # noqa: E402  (pytest puts tests/ on sys.path: no __init__.py there)


async def _reply_during_send(session):
    """nbclient's pattern: await the shell reply, the reply arrives while the loop is busy, then a comm_msg is sent.

    Returns whether the awaited poll saw the reply within 2 s.
    """
    import zmq.asyncio

    actx = zmq.asyncio.Context()
    router = zmq.Context.instance().socket(zmq.ROUTER)
    dealer = actx.socket(zmq.DEALER)
    try:
        port = router.bind_to_random_port("tcp://127.0.0.1")
        dealer.connect(f"tcp://127.0.0.1:{port}")
        session.send(dealer, "execute_request", {})
        ident = router.recv_multipart()[0]
        waiting = asyncio.ensure_future(dealer.poll(None))   # jupyter_client's get_msg(timeout=None)
        await asyncio.sleep(0.05)
        router.send_multipart([ident, b"execute_reply"])
        time.sleep(0.05)                                      # the loop is busy while the reply arrives
        session.send(dealer, "comm_msg", {})                 # the Output widget stand-in's sync_state
        done, _ = await asyncio.wait([waiting], timeout=2.0)
        waiting.cancel()
        return bool(done)
    finally:
        dealer.close(0)
        router.close(0)


def test_a_reply_arriving_before_a_send_is_delivered():
    from jupyter_client.session import Session

    original = rearm_after_send()
    try:
        assert all(asyncio.run(_reply_during_send(Session())) for _ in range(3))
    finally:
        Session.send = original
