"""Affordance evaluation: the AGD20K (KLD, SIM, NSS) and PIAD (aIoU, AUC, SIM, MAE) metrics exactly as their
reference code computes them, readers of the data sets' published layouts, and adapters from this system's
3D regions to each benchmark's prediction (a 2D heat map; per-point scores). Pure logic: numpy, OpenCV
(the reference resizes with it), scikit-learn (ROC AUC), scipy."""
