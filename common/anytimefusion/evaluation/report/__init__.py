"""The report: the paper's figures and tables from one's own recordings, as one HTML page.

* :mod:`.figures_calib` — Fig. 7 (Stage II curve), Fig. 8 (azimuth before/after over the radar
  image), Fig. 9 (obstacle positions before/after IPM optimisation);
* :mod:`.figures_fusion` — Fig. 10 (error polygons, radar contours, matched pairs) and tracks;
* :mod:`.collect` — what to draw, derived from a ``pipeline.run_offline`` result and truth;
* :mod:`.html` — the page and Tables II/III beside the paper's;
* :mod:`.build` — runs the pipeline and evaluation over recordings and writes the page.

The figure functions are pure (results in, a matplotlib ``Figure`` out, Agg canvas); no number
of the method is computed here that the pipeline or evaluation modules do not give.
"""
