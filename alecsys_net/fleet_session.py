"""The Zenoh session settings every process of a CS fleet uses (they must agree)."""

from __future__ import annotations

import json

from alecsys_net.zenoh_transport import ZenohConfig

CONNECT_RETRY = json.dumps({"period_init_ms": 20, "period_max_ms": 200,
                            "period_increase_factor": 1.5})
"""Workers start in parallel, so a neighbour's endpoint is often not up yet: retry quickly
instead of Zenoh's default 1 s first back-off."""


def fleet_zenoh_config(listen: tuple[str, ...], connect: tuple[str, ...],
                       low_latency: bool) -> ZenohConfig:
    """Peer mode, explicit endpoints, no multicast or gossip (links are exactly the topology's),
    BLOCK congestion control comes from ZenohTransport.publish."""
    return ZenohConfig(mode="peer", listen=listen, connect=connect, low_latency=low_latency,
                       extra=(("connect/retry", CONNECT_RETRY),))
