"""What the commands write: the check document and summary, the results directory."""
