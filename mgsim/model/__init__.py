"""Model assembly: state layout and plant matrices built from a validated scenario."""
