"""CasADi problem definitions for quadcbf.

Data flows one way: ``codegen`` builds CasADi expressions from the paper's equations and
``codegen.emit`` writes them as C into ``generated/``; ``harness`` and ``firmware_sim`` only
read ``generated/``. Nothing here imports either of them.
"""
