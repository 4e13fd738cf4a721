"""The robustness study in one package: settings (config), exact evaluation (evaluate), verdicts
(verdict), the coverage mechanism (mechanism) and the plain headline (headline).

Callers import from here; the split keeps each file to one idea.
"""

from rlinf.study.robustness.config import (
    CONVENTIONS,
    DEFAULT_BETAS,
    DEFAULT_PS,
    ROBUST_COLUMNS,
    ROBUST_ENVS,
    Agent,
    RobustConfig,
)
from rlinf.study.robustness.evaluate import RobustResult, robustness
from rlinf.study.robustness.headline import LEGEND, METHOD, agent_words, answer_note, headline, student_table
from rlinf.study.robustness.mechanism import mechanism, mechanism_json, mechanism_lines, mechanism_measures
from rlinf.study.robustness.verdict import (
    READINGS,
    Comparison,
    compare,
    comparisons,
    hangs_on,
    shown_agents,
    verdict_json,
)

__all__ = [
    "CONVENTIONS",
    "DEFAULT_BETAS",
    "DEFAULT_PS",
    "READINGS",
    "ROBUST_COLUMNS",
    "ROBUST_ENVS",
    "Agent",
    "Comparison",
    "RobustConfig",
    "RobustResult",
    "compare",
    "comparisons",
    "hangs_on",
    "LEGEND",
    "METHOD",
    "answer_note",
    "agent_words",
    "headline",
    "mechanism",
    "mechanism_json",
    "mechanism_lines",
    "mechanism_measures",
    "student_table",
    "robustness",
    "shown_agents",
    "verdict_json",
]
