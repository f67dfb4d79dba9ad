"""Write a validated scenario back as YAML text: what a results file records as having run."""

from __future__ import annotations

import yaml

from mgsim.scenario.scenario import Scenario

HEADER = (
    "# The effective scenario of this run (after --set, --controller and --t-end), as mgsim\n"
    "# validated it: every field, defaults included; quantities in SI units (ohm, H, F, s, V,\n"
    "# VA, Hz), powers and voltage settings in per unit. mgsim run reads it like any scenario.\n"
)
"""Comment block at the top of :func:`scenario_yaml`'s text."""


def scenario_yaml(sc: Scenario, header: bool = True) -> str:
    """The scenario as YAML text that loads back to an equal :class:`Scenario`.

    Parameters
    ----------
    sc
        A validated scenario.
    header
        Start with the :data:`HEADER` comment block.

    Returns
    -------
    str
        Every field (defaults included) under its file name (``from`` for lines and links),
        quantities as plain SI numbers [ohm, H, F, s, V, VA, Hz].
    """
    data = sc.model_dump(mode="json", by_alias=True)
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)
    return (HEADER if header else "") + text
