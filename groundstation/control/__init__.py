"""Control core (section II.C and V of the paper): plant models, PD, compensation, follower."""
