"""What the paper's studies share: the paper's scenarios and controllers, and how a claim is
stated and tabled (a verdict is computed from metrics, never written by hand)."""

from dataclasses import dataclass

PAPER_SCENARIOS = ("nominal", "disturbance", "parametric")
PAPER_CONTROLLERS = ("atsmc", "smc", "atsm", "aqcsm", "pid")


@dataclass(frozen=True)
class Claim:
    section: str
    paper: str
    measured: str
    holds: bool


NEVER_SETTLED = "never (outside the 2 % band at the end)"


def claims_table(claims: list[Claim]) -> list[str]:
    """The Markdown table every report shows its claims in."""
    return [
        "| section | the paper says | this run measured | holds |",
        "|---|---|---|---|",
        *(f"| {c.section} | {c.paper} | {c.measured} | {'yes' if c.holds else '**no**'} |"
          for c in claims),
    ]  # fmt: skip
