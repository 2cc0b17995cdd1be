"""System identification of the plant of eq. (1): the excitation signals, their log, the fit."""
