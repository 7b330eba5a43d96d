"""Thin runtime: load the generated library, bind buffers once, integrate, record, plot."""
