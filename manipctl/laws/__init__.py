"""Control laws: the ControlLaw object, the paper's laws and a registry."""
