"""CasADi problem definitions for quadcbf.

Data flows one way: ``codegen`` builds CasADi expressions from the paper's equations and
``codegen.emit`` writes them as C into ``generated/``. Nothing here imports ``harness`` or
``firmware_sim``. The flight path (the closed loop, the SITL vehicle) runs only the
generated C. The harness imports ``codegen`` where it needs the symbolic problem itself:
``quadcbf generate``, the reference solvers of the agreement study and the acados peer
(IPOPT and acados on the same NLP), and the profile's CasADi-evaluated baseline.
"""
