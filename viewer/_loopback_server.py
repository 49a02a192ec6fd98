"""Run meshcat's server with its web (tornado) listener bound to 127.0.0.1.

meshcat binds its ZeroMQ socket to 127.0.0.1 but calls tornado's ``Application.listen(port)``
without an address, i.e. on every interface. This wrapper pins the address before starting it.
"""

import tornado.web

_listen = tornado.web.Application.listen


def _loopback_listen(self, port, address="", **kw):
    return _listen(self, port, address="127.0.0.1", **kw)


tornado.web.Application.listen = _loopback_listen

if __name__ == "__main__":
    from meshcat.servers.zmqserver import main

    main()
