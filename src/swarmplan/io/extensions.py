"""Does a raw scenario use the extended features?  (No pyproj, no pyogrio here.)

Kept apart from :mod:`swarmplan.io.resolve` so that loading a local-metre scenario
never imports the geographic libraries.
"""

from __future__ import annotations


def domains_of(raw: dict) -> dict:
    """The ``domains`` mapping of a raw scenario, ``{}`` if it has none."""
    domains = raw.get("domains")
    return domains if isinstance(domains, dict) else {}


def fences_of(domain: dict):
    """(field suffix, fence) for the keep-in and every keep-out of a domain dict."""
    if not isinstance(domain, dict):
        return
    if isinstance(domain.get("keep_in"), dict):
        yield "keep_in", domain["keep_in"]
    keep_out = domain.get("keep_out")
    if isinstance(keep_out, list):
        for j, fence in enumerate(keep_out):
            if isinstance(fence, dict):
                yield f"keep_out[{j}]", fence


def uses_extensions(raw: dict) -> bool:
    """True when the scenario needs :func:`~swarmplan.io.resolve.resolve_scenario`.

    That is: a top-level ``crs``, a domain ``qgc_fence``, a ``{"type": "file"}`` fence,
    or a ``fence_margin_m`` (of a domain or of a fence).
    """
    if not isinstance(raw, dict):
        return False
    if "crs" in raw:
        return True
    for domain in domains_of(raw).values():
        if isinstance(domain, dict) and ("qgc_fence" in domain or "fence_margin_m" in domain):
            return True
        if any(f.get("type") == "file" or "fence_margin_m" in f for _, f in fences_of(domain)):
            return True
    return False
