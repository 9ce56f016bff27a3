"""papc: prioritized and separated periodic/aperiodic task control."""
