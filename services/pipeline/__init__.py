"""The stage graph and its executors. Embedded mode (no broker) runs the stages in-process."""
