"""A python extractor of the discharge test: the mean radius of the particles at the end, mm."""

import numpy as np


def mean_radius_mm(run, dump="final.dump"):
    return float(np.mean(run.last_frame(dump).data["radius"])) * 1e3
