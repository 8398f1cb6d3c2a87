"""The panels of one tab, each built from the lesson's declaration: the controls on the left,
the report, live scope, experiments, sweep and lesson text on the right (see
:mod:`lab.server.layout`)."""
