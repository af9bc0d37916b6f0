"""Post-processing of recorded runs (pure numpy/scipy, no engine dependency).

fha        finite helical axes between poses, resampling at flexion steps, pose smoothing
fits       polynomial / linear-range / sigmoid fits with R^2 and slopes
excursion  analytic tendon excursion models (L1, L2, L3, An & Chao, Fischer,
           Armstrong & Chaffin) and the numerical moment arm
"""
