"""What several test files share: known answers from the paper's formulas (``funnel_reference``),
the rtamt oracle (``rtamt_oracle``), synthetic results and the browser (``report``)."""
