"""The colour model: samples of the balloon's colour in, a fitted model in a profile out.

* :mod:`.gaussian`: the Gaussian model in the LAB A/B plane (the seed's; pure numpy/scipy).
* :mod:`.mixture`: mixtures (EM) and background rejection, beyond the single Gaussian.
* :mod:`.samples`: A/B sample files: `balloon sample`'s CSV and the seed's legacy text.
* :mod:`.frames`: grid-cell samples taken from labelled still frames.
* :mod:`.fit`: fitting a model from samples (or labelled frames) into a profile (`balloon fit`).
* :mod:`.checks`: the fit's warnings (grey passes, two clusters, too few samples).
* :mod:`.plot`: the fit's figure as PNG bytes (matplotlib).

No imports here: scipy, scikit-learn and matplotlib load only where a module needs them.
"""
