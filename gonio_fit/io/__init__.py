"""Input and output: instrument readers, the control-point document, exports, reports,
atomic writes."""
