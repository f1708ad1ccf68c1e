"""Execution control (the paper's figure 10): plan, execute; on an event react while diagnosing, repair, adjust."""
