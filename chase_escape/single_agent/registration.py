"""Gymnasium ids of the single-agent views, for scripts that name envs by id (CleanRL, the SB3 zoo):

>>> import gymnasium, chase_escape
>>> env = gymnasium.make("chase_escape/Chaser-v0", chaser="agile", escapee="flee")

``chase_escape/Chaser-v0`` is :class:`~chase_escape.single_agent.wrappers.ChaserEnv` and
``chase_escape/Escapee-v0`` :class:`~chase_escape.single_agent.wrappers.EscapeeEnv`; keywords of
``gymnasium.make`` go to the class. The ids are registered when this package's views are imported
(``from chase_escape import ChaserEnv``), and by ``import chase_escape`` when Gymnasium is already
loaded: the package's own import never loads Gymnasium (its pure modules stay light).
"""

from __future__ import annotations

import gymnasium

IDS = {
    "chase_escape/Chaser-v0": "chase_escape.single_agent.wrappers:ChaserEnv",
    "chase_escape/Escapee-v0": "chase_escape.single_agent.wrappers:EscapeeEnv",
}


def register_ids() -> None:
    """Register :data:`IDS` with Gymnasium (again is a no-op)."""
    for env_id, entry_point in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


register_ids()
