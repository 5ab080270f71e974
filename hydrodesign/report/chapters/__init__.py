"""Report chapters, each a function ``(ReportContext) -> ChapterContent``.

A chapter reads the model from the context (``ctx.system``, ``ctx.dae``, ``ctx.info``), writes
figures to ``ctx.figure_path(name)``, may share results with later chapters through
``ctx.cache``, and returns its title, Typst body and figures. Build the body with
:mod:`hydrodesign.report.markup` (escaped text, tables, figures, equations) and never put raw
user text into it. The assembler numbers the chapters as top-level sections; inside a chapter use
``markup.heading(..., level=2)`` for sub-sections.
"""

from .control import control_design
from .cushioning import cushioning
from .description import system_description
from .diagnosis import sim_to_real_diagnosis
from .identification import identification
from .line_loop import line_loop_chapter
from .linear import linear_analysis
from .lines import transmission_lines
from .parameters import parameter_table
from .summary import summary
from .title import contents, title_page
from .valve import valve_nonlinearities

#: The standard report, in order (the summary is written last, from the others' findings).
DEFAULT_CHAPTERS = [title_page, contents, summary, system_description, parameter_table,
                    linear_analysis,
                    valve_nonlinearities, transmission_lines, control_design, line_loop_chapter,
                    cushioning]

#: Appended when the report is given a measurement campaign (``hydrodesign report --campaign``).
CAMPAIGN_CHAPTERS = [identification, sim_to_real_diagnosis]

__all__ = ["CAMPAIGN_CHAPTERS", "DEFAULT_CHAPTERS", "contents", "control_design", "cushioning",
           "identification", "line_loop_chapter", "linear_analysis", "parameter_table",
           "sim_to_real_diagnosis", "summary", "system_description",
           "title_page", "transmission_lines", "valve_nonlinearities"]
