backend: local
ray_address: auto
ray_agents_per_task: 0
ray_cpus_per_task: 1
ray_gpus_per_task: 1.0
ray_max_retries: 2
name: kinbest-2026-12-18
runs_dir: /work/runs
source_cycles:
- UDDS
- FTP75
- HWFET
- US06
- WLTC3b
source_order: shuffled
target_cycle: NEDC
source_episodes: 100
target_episodes: 100
target_seeds: 1
base_seed: 0
soc_init: 0.6
reward_basis: project
target_soc_reserve_share: 0.5
target_checkpoint: best
gaussian_variances:
- 0.02
- 0.03
- 0.04
- 0.05
- 0.06
ou_variances:
- 0.08
- 0.09
- 0.1
- 0.11
- 0.13
param_variances:
- 0.03
- 0.04
mix_gaussian_ps:
- 0.06
- 0.03
mix_ou_ps:
- 0.09
- 0.03
target_gaussian_variance: 0.04
target_ou_variance: 0.1
target_param_variance: 0.03
target_mix_gaussian_variance: 0.06
noise_basis: paper_code
param_noise_kind: adaptive
selection_window: 20
selection_converged_tol: 0.05
early_stop: true
source_min_episodes: 40
target_min_episodes: 40
jp_episodes: 10
ap_episodes: 20
tt_band: 0.05
tt_window: 5
learning_starts: 1000
buffer_size: 50000
checkpoint_every: 10
dp_soc_step: 0.001
dp_power_step_w: 1000.0
extra_cycles:
- /work/shared/reference/cycles/Standard_ChinaCity.csv?name=ChinaCity
- /work/shared/reference/cycles/Standard_JN1015.csv?name=JN1015
- /work/shared/reference/cycles/Standard_LA92_2.csv?name=LA92_2
- /work/shared/reference/cycles/Standard_WVUCITY.csv?name=WVUCITY
- /work/shared/reference/cycles/Standard_WVUINTER.csv?name=WVUINTER
- /work/shared/reference/cycles/Standard_WVUSUB.csv?name=WVUSUB
write_bags: true
paper_values: ''
device: cpu
threads: 2
workers: 2
progress: true
