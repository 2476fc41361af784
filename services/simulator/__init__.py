"""Scene kit: procedural part-annotated objects, tabletop scenes and their ground truth."""
