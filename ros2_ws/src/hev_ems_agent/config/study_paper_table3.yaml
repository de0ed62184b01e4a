# The published Table III of Xu et al., "A Comparative Study of Deep Reinforcement Learning-based
# Transferable Energy Management Strategies for Hybrid Electric Vehicles" (IEEE IV 2022),
# "Mean reward and Iteration Number of Target Network" — for comparison only.
#
# Provenance: transcribed from the paper's Table III (published figures, quoted; never tune a
# default to them). Target NEDC, 300 episodes, one run per cell (no seeds, no intervals).
# JP = "Mean Return (First 50 Episodes)", AP = "Mean Return (Convergence Interval)" (the text
# puts it at episodes 50-300), TT = "Iteration Number" of convergence, episodes. JP and AP are
# most likely the mean reward per step of an episode, in the basis of the paper's code
# (hev_sim.envs.reward basis paper_code: engine fuel g/s, SoC term 350(0.6-SoC)^2 only outside
# [0.6, 0.85], SoC0 0.65); the study sets them beside its own paper_code-basis figures.
# Initialisations: TFS = from scratch; the sources the paper transferred (Gaussian_AS s2 0.06,
# OU_AS s2 0.09, Gaussian_PS s2 0.03, APS = OU 0.09 & parameter 0.03).
# Keys: exploration (none, gaussian_as, ou_as, ps, as_ps) -> initialisation
# (TFS, Gaussian_AS, OU_AS, Gaussian_PS, APS) -> metric (JP, AP, TT). null = not available.
source: "Xu et al., IEEE IV 2022, Table III (transcribed; mean reward per step in the paper code's basis, TT in episodes)"
basis: paper_code
values:
  none:
    TFS: {JP: -21.6386, AP: -1.2101, TT: 30}
    Gaussian_AS: {JP: -0.9186, AP: -1.054, TT: 20}
    OU_AS: {JP: -0.9451, AP: -1.2019, TT: 29}
    Gaussian_PS: {JP: -0.9009, AP: -1.4133, TT: 21}
    APS: {JP: -2.0715, AP: -1.1878, TT: 29}
  gaussian_as:
    TFS: {JP: -20.9453, AP: -0.8766, TT: 36}
    Gaussian_AS: {JP: -0.878, AP: -0.8776, TT: 35}
    OU_AS: {JP: -0.9748, AP: -0.8908, TT: 30}
    Gaussian_PS: {JP: -0.7987, AP: -0.9071, TT: 25}
    APS: {JP: -1.7628, AP: -0.9159, TT: 32}
  ou_as:
    TFS: {JP: -25.333, AP: -1.1527, TT: 36}
    Gaussian_AS: {JP: -1.1239, AP: -1.0585, TT: 24}
    OU_AS: {JP: -0.9035, AP: -1.0417, TT: 22}
    Gaussian_PS: {JP: -0.872, AP: -1.1611, TT: 31}
    APS: {JP: -2.3262, AP: -1.0474, TT: 23}
  ps:
    TFS: {JP: -21.6009, AP: -1.1523, TT: 35}
    Gaussian_AS: {JP: -1.025, AP: -1.1132, TT: 21}
    OU_AS: {JP: -1.1109, AP: -1.1652, TT: 22}
    Gaussian_PS: {JP: -1.5669, AP: -1.2466, TT: 34}
    APS: {JP: -4.455, AP: -1.2734, TT: 30}
  as_ps:
    TFS: {JP: -21.1288, AP: -1.0919, TT: 35}
    Gaussian_AS: {JP: -1.4819, AP: -1.0066, TT: 31}
    OU_AS: {JP: -0.9408, AP: -1.1473, TT: 27}
    Gaussian_PS: {JP: -13.8613, AP: -0.9998, TT: 24}
    APS: {JP: -2.612, AP: -1.1589, TT: 30}
