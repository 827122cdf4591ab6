"""fel: feedback error learning for rhythmic motor primitives (Gopalan, Deisenroth, Peters).

Data flow: config -> robot -> primitive -> controller -> learner -> simulation -> experiment -> results -> plots.
"""

__version__ = "0.1.0"
