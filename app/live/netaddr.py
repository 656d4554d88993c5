"""Where the app listens: checking ``--host`` before a server starts, and the URLs to print.

:func:`check_host` binds a throw-away socket to each address the host name resolves to
(port 0, nothing sent): an address that is not on this machine fails at once with
``EADDRNOTAVAIL`` instead of a server that never answers.
"""

from __future__ import annotations

import ipaddress
import socket

__all__ = ["HostError", "browser_urls", "check_host", "is_loopback", "lan_addresses"]

WILDCARDS = ("0.0.0.0", "::")


class HostError(ValueError):
    """A ``--host`` the app cannot listen on; the message says why and what would do."""


def _resolve(host: str) -> list[tuple[int, str]]:
    """(family, address) of each address ``host`` names, or HostError."""
    if not isinstance(host, str) or not host.strip():
        raise HostError(
            f"--host: expected an address such as 127.0.0.1 (this machine only), 0.0.0.0 "
            f"(every interface) or ::1, got {host!r}"
        )
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as exc:
        raise HostError(f"--host {host}: not an address or a known host name ({exc})") from None
    out = []
    for family, _, _, _, addr in infos:
        if (family, addr[0]) not in out:
            out.append((family, addr[0]))
    return out


def check_host(host: str) -> None:
    """Raise HostError unless every address of ``host`` can be bound on this machine."""
    for family, addr in _resolve(host):
        try:
            with socket.socket(family, socket.SOCK_STREAM) as s:
                s.bind((addr, 0))
        except OSError as exc:
            raise HostError(
                f"--host {host}: {addr} is not an address of this machine ({exc.strerror}); "
                "use 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)"
            ) from None


def is_loopback(host: str) -> bool:
    """Whether every address of ``host`` is a loopback address (127.x, ::1)."""
    try:
        return all(ipaddress.ip_address(a.split("%")[0]).is_loopback for _, a in _resolve(host))
    except (HostError, ValueError):
        return False


def _url(addr: str, port: int) -> str:
    try:
        ip = ipaddress.ip_address(addr.split("%")[0])
    except ValueError:
        return f"http://{addr}:{port}"  # a host name
    return f"http://[{ip}]:{port}" if ip.version == 6 else f"http://{ip}:{port}"


SIOCGIFADDR = 0x8915  # Linux ioctl: an interface's IPv4 address (no packet is sent)


def lan_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback, one per interface that has one
    (Linux: ``SIOCGIFADDR`` on each interface of ``socket.if_nameindex()``; elsewhere, or
    if that fails, none). Read from the kernel: nothing is sent and nothing connected."""
    try:
        import fcntl
        import struct

        names = [name for _, name in socket.if_nameindex()]
    except (ImportError, OSError, AttributeError):
        return []
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        for name in names:
            try:
                raw = fcntl.ioctl(probe.fileno(), SIOCGIFADDR,
                                  struct.pack("256s", name.encode()[:15]))
            except OSError:  # no IPv4 address on this interface
                continue
            addr = socket.inet_ntoa(raw[20:24])
            if not ipaddress.ip_address(addr).is_loopback and addr not in out:
                out.append(addr)
    return out


def browser_urls(host: str, port: int) -> list[str]:
    """URLs a browser can open for a server on ``host``: the first for this machine, then
    (for 0.0.0.0 / ::) its LAN addresses (:func:`lan_addresses`: what another machine
    types), then its name and the other addresses the name resolves to."""
    if host not in WILDCARDS:
        return [_url(host, port)]
    urls = [_url("127.0.0.1" if host == "0.0.0.0" else "::1", port)]
    name = socket.gethostname()
    try:
        addrs = [a for _, a in _resolve(name)]
    except HostError:
        addrs = []
    for a in [*lan_addresses(), name, *addrs]:
        ip = None
        try:
            ip = ipaddress.ip_address(a.split("%")[0])
        except ValueError:
            pass
        if ip is not None and (ip.is_loopback or (host == "0.0.0.0" and ip.version == 6)):
            continue
        u = _url(a, port)
        if u not in urls:
            urls.append(u)
    return urls
