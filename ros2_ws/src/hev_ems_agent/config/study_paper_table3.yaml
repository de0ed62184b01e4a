# The published Table III of Xu et al., "A Comparative Study of Deep Reinforcement Learning-based
# Transferable Energy Management Strategies for HEVs" — OPTIONAL, for comparison only.
#
# The paper's numbers are NOT available offline where this project was built, so every value is
# null and the study's Table III shows "n/a" in the "paper" columns (REPORT.md says so).
# To compare, copy the values from the paper into this file (or a copy passed with
# `hev-ems study --paper-values FILE`): JP and AP in mean reward per step, TT in episodes.
# Keys: exploration (none, gaussian_as, ou_as, ps, as_ps) → initialisation
# (TFS, Gaussian_AS, OU_AS, Gaussian_PS, APS) → metric (JP, AP, TT). Never invent values.
source: "Xu et al., Table III (not transcribed)"
values:
  none:
    TFS: {JP: null, AP: null, TT: null}
    Gaussian_AS: {JP: null, AP: null, TT: null}
    OU_AS: {JP: null, AP: null, TT: null}
    Gaussian_PS: {JP: null, AP: null, TT: null}
    APS: {JP: null, AP: null, TT: null}
  gaussian_as:
    TFS: {JP: null, AP: null, TT: null}
    Gaussian_AS: {JP: null, AP: null, TT: null}
    OU_AS: {JP: null, AP: null, TT: null}
    Gaussian_PS: {JP: null, AP: null, TT: null}
    APS: {JP: null, AP: null, TT: null}
  ou_as:
    TFS: {JP: null, AP: null, TT: null}
    Gaussian_AS: {JP: null, AP: null, TT: null}
    OU_AS: {JP: null, AP: null, TT: null}
    Gaussian_PS: {JP: null, AP: null, TT: null}
    APS: {JP: null, AP: null, TT: null}
  ps:
    TFS: {JP: null, AP: null, TT: null}
    Gaussian_AS: {JP: null, AP: null, TT: null}
    OU_AS: {JP: null, AP: null, TT: null}
    Gaussian_PS: {JP: null, AP: null, TT: null}
    APS: {JP: null, AP: null, TT: null}
  as_ps:
    TFS: {JP: null, AP: null, TT: null}
    Gaussian_AS: {JP: null, AP: null, TT: null}
    OU_AS: {JP: null, AP: null, TT: null}
    Gaussian_PS: {JP: null, AP: null, TT: null}
    APS: {JP: null, AP: null, TT: null}
