"""quadcbf harness: builds generated/ with cffi and flies it in closed loop."""
