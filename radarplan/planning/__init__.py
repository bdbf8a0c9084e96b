"""Planning: the generic OCP layer, the planner's stages and the verifier."""
