"""`alecsys env-service`: the fleet's environment as its own process.

Serves one world per slot (``alecsys/<run>-w<slot>/world/...``; two slots when modular
shaping trains CS-play and CS-hide at the same time, each in its own world), holds the
``alecsys/<run>/environment/ready`` token, and exits when the launcher's token vanishes or on
SIGTERM/SIGINT.
"""

from __future__ import annotations

import sys
import threading

from alecsys_net.lifetime import stop_on_signals
from deploy import keys
from deploy.watchdog import wait_while_launcher_lives


def run_env_service(run: str, listen: str, slots: int, low_latency: bool,
                    startup_timeout: float = 60.0) -> int:
    from alecsys_net.fleet_session import fleet_zenoh_config
    from alecsys_net.zenoh_transport import ZenohTransport
    from world.service import WorldService

    stop = threading.Event()
    stop_on_signals(stop)
    with ZenohTransport(fleet_zenoh_config((listen,), (), low_latency)) as transport:
        services = [WorldService(transport, keys.world_run(run, s)) for s in range(slots)]
        token = transport.declare_liveliness(keys.env_ready(run))
        try:
            why = wait_while_launcher_lives(transport, keys.launcher(run), stop, startup_timeout)
        finally:
            token.close()
            for service in services:
                service.close()
    bad = sum(s.errors for s in services)
    print(f"environment: {why} ({bad} bad requests answered)", file=sys.stderr, flush=True)
    return 0 if why in ("stopped", "launcher gone") else 1
