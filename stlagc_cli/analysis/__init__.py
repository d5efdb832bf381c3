"""What the paper asks before synthesis: the three graphs, the conditions, predicate analysis, funnel synthesis."""
