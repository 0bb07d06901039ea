"""binsim-loop: active binaural localization in simulation (Bustamante & Danès, IROS 2017)."""
