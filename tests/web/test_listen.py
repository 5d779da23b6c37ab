"""The game server's listening socket: what asyncio makes of the connections it accepts.

Frames are small and flow one way; with Nagle's algorithm on, each waited for the ACK that the
client's next input carried (end-to-end p95 71 ms at 30 Hz instead of ~40). asyncio turns
Nagle off only for sockets whose proto is IPPROTO_TCP, which a plain ``socket.socket(family,
SOCK_STREAM)`` is not.
"""

import asyncio
import socket

from taskgames.web.listen import bind_socket


def test_accepted_connections_have_nagle_off():
    async def main() -> int:
        accepted: asyncio.Future = asyncio.get_running_loop().create_future()

        async def on_client(reader, writer):
            sock = writer.get_extra_info("socket")
            accepted.set_result(sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))
            writer.close()

        server = await asyncio.start_server(on_client, sock=bind_socket("127.0.0.1", 0))
        port = server.sockets[0].getsockname()[1]
        # A client socket of proto 0 (as many clients make them): the server side must not
        # depend on it.
        client = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        client.setblocking(False)
        await asyncio.get_running_loop().sock_connect(client, ("127.0.0.1", port))
        try:
            return await asyncio.wait_for(accepted, 5.0)
        finally:
            client.close()
            server.close()
            await server.wait_closed()

    assert asyncio.run(main()) != 0


def test_the_listener_is_a_tcp_socket_with_nodelay():
    sock = bind_socket("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) != 0
    finally:
        sock.close()
