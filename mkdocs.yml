# The documentation site: `mkdocs build --strict` (tests/test_docs_site.py builds it).
# The API pages are generated from the docstrings by mkdocstrings (numpy style).
site_name: handreach
site_description: >-
  A two-link arm learns to reach a seen target by reinforcement learning alone:
  a reproduction of Shibata, Sugisaka & Ito, "Hand Reaching Movement Acquired
  through Reinforcement Learning".
docs_dir: docs
strict: true

# Material: the navigation is a sidebar (the default theme's top bar wrapped onto three rows), each
# section folded until opened; the page's own contents on the right.
theme:
  name: material
  features:
    - navigation.top
    - search.highlight

# Wide tables and code blocks scroll inside their own box, folder names in tables stay whole, and
# the page is wider on a wide screen (tests/test_docs_site.py checks the rules and, in Chromium,
# that nothing is cut at 1200 and 1700 px).
extra_css:
  - stylesheets/extra.css

nav:
  - Home: index.md
  - Readings of the paper: readings.md
  - Architecture: architecture.md
  - Tuning: tuning.md
  - Movement metrics: metrics.md
  - Human reaching models: human-models.md
  - Experiments:
      - Experiments: experiments.md
      - "Example: summary": results/example/summary.md
      - "Example: comparisons": results/example/comparisons.md
  - "Findings: what makes the reach human-like":
      - Findings: findings.md
      - "E1 learning: summary": results/e1/summary.md
      - "E1 learning: comparisons": results/e1/comparisons.md
      - "E1: the joint-speed clip": results/e1/clip_analysis_3M.md
      - "E2 sensor: summary": results/e2/summary.md
      - "E2 sensor: comparisons": results/e2/comparisons.md
      - "E3 hidden neurons: summary": results/e3/summary.md
      - "E3 hidden neurons: comparisons": results/e3/comparisons.md
      - "E4 learning choices: summary": results/e4/summary.md
      - "E4 learning choices: comparisons": results/e4/comparisons.md
      - "E5 levers: summary": results/e5/summary.md
      - "E5 levers: comparisons": results/e5/comparisons.md
      - "E6 dwell-stop screen: summary": results/e6/summary.md
      - "E6 dwell-stop screen: comparisons": results/e6/comparisons.md
      - "E7 gentle stop screen: summary": results/e7/summary.md
      - "E7 gentle stop screen: comparisons": results/e7/comparisons.md
      - "E8 human-like config: summary": results/e8/summary.md
      - "E8 human-like config: comparisons": results/e8/comparisons.md
      - "E8 under the movement rule": results/e8/new_rule.md
      - "E8 under the movement rule: summary": results/e8/new_rule/summary.md
      - "E8 under the movement rule: comparisons": results/e8/new_rule/comparisons.md
      - "Human-like config vs human models": results/human-like/compare/compare.md
      - "E9 torque seen: summary": results/e9/summary.md
      - "E9 torque seen: comparisons": results/e9/comparisons.md
      - "E10 a learnable stop (screen): summary": results/e10/summary.md
      - "E10 a learnable stop (screen): comparisons": results/e10/comparisons.md
      - "E11 torque-change weights (screen): summary": results/e11/summary.md
      - "E11 torque-change weights (screen): comparisons": results/e11/comparisons.md
      - "E12 torque change on the mean command (screen): summary": results/e12/summary.md
      - "E12 torque change on the mean command (screen): comparisons": results/e12/comparisons.md
      - "E13 the time held seen (screen): summary": results/e13/summary.md
      - "E13 the time held seen (screen): comparisons": results/e13/comparisons.md
      - "E14 the clock seen (screen)": results/e14/index.md
      - "E14 the clock seen (screen): summary": results/e14/summary.md
      - "E14 the clock seen (screen): comparisons": results/e14/comparisons.md
      - "What each objective allows at best": results/objectives/summary.md
      - "Learners on the human-like objective: PPO / SAC screen": results/learners/ppo_sac_screen.md
      - "PPO against the paper's learner: 10 seeds": results/learners/ppo_confirmation.md
      - "The learners as one plan": results/learners/plan/index.md
      - "The learners as one plan: summary": results/learners/plan/summary.md
      - "The learners as one plan: comparisons": results/learners/plan/comparisons.md
      - "The learners' screens as one plan": results/learners/screens/index.md
      - "The learners' screens as one plan: summary": results/learners/screens/summary.md
      - "The learners' screens as one plan: comparisons": results/learners/screens/comparisons.md
      - "Gradient-trained controller: screen": results/gradient/summary.md
      - "The gradient controller on the minimum-jerk loss: six tuning runs as a plan": results/gradient/minjerk-tuning/index.md
      - "The minimum-jerk tuning runs: summary": results/gradient/minjerk-tuning/summary.md
      - "The minimum-jerk tuning runs: comparisons": results/gradient/minjerk-tuning/comparisons.md
      - "Goal 1: the GRU 10-seed confirmation": results/gradient/goal1/index.md
      - "Goal 1: summary": results/gradient/goal1/summary.md
      - "Goal 1: comparisons": results/gradient/goal1/comparisons.md
      - "Goal 1 reached: the GRU trained to a plateau, 10 seeds": results/gradient/goal1-converged/index.md
      - "Goal 1 reached: summary": results/gradient/goal1-converged/summary.md
      - "Goal 1 reached: comparisons": results/gradient/goal1-converged/comparisons.md
      - "The GRU trained to a plateau: tuning screen (partial)": results/gradient/convergence/index.md
      - "Tuning screen: summary": results/gradient/convergence/summary.md
      - "Tuning screen: comparisons": results/gradient/convergence/comparisons.md
      - "Goal 2: a first screen (effort through the second-order actuator)": results/gradient/goal2-screen/index.md
      - "Goal 2 screen: summary": results/gradient/goal2-screen/summary.md
      - "Goal 2 screen: comparisons": results/gradient/goal2-screen/comparisons.md
      - "Goal 2: torque change through the second-order actuator (screens)": results/gradient/goal2-torque-change/index.md
      - "Goal 2 torque change screen: summary": results/gradient/goal2-torque-change/summary.md
      - "Goal 2 torque change screen: comparisons": results/gradient/goal2-torque-change/comparisons.md
      - "Goal 2 torque change 100 screen: summary": results/gradient/goal2-torque-change/w100/summary.md
      - "Goal 2: the torque-change GRU on 10 untouched seeds": results/gradient/goal2-confirm/index.md
      - "Goal 2 confirmation: summary": results/gradient/goal2-confirm/summary.md
      - "Goal 2 confirmation: comparisons": results/gradient/goal2-confirm/comparisons.md
      - "Goal 2, second confirmation: the 128-unit GRU": results/gradient/goal2-confirm128/index.md
      - "Goal 2 second confirmation: summary": results/gradient/goal2-confirm128/summary.md
      - "Goal 2 second confirmation: comparisons": results/gradient/goal2-confirm128/comparisons.md
      - "Goal 2, a diagnostic: trained on to the budget": results/gradient/goal2-trained-on/index.md
      - "Goal 2 diagnostic: summary": results/gradient/goal2-trained-on/summary.md
      - "Goal 2 diagnostic: comparisons": results/gradient/goal2-trained-on/comparisons.md
      - "Goal 2, third confirmation: trained to the budget": results/gradient/goal2-confirm128-budget/index.md
      - "Goal 2 third confirmation: summary": results/gradient/goal2-confirm128-budget/summary.md
      - "Goal 2 third confirmation: comparisons": results/gradient/goal2-confirm128-budget/comparisons.md
      - "Goal 2: the end point's precision (screens)": results/gradient/goal2-precision/index.md
      - "Goal 2 precision screen: summary": results/gradient/goal2-precision/summary.md
      - "Goal 2 precision screen: comparisons": results/gradient/goal2-precision/comparisons.md
      - "Goal 2: minimum endpoint variance, the learner (screen)": results/gradient/goal2-noise/index.md
      - "Goal 2 minimum-variance screen: summary": results/gradient/goal2-noise/summary.md
      - "Goal 2 minimum-variance screen: comparisons": results/gradient/goal2-noise/comparisons.md
      - "MotorNet as a peer: screen": results/motornet/index.md
      - "The optimum of the gradient loss": results/loss_optimum/summary.md
      - "The optimum of the gradient loss: torque seen, Fig. 3": results/loss_optimum/torque-seen-fig3/table.md
      - "The optimum of the gradient loss: human-like, Fig. 3": results/loss_optimum/human-like-fig3/table.md
      - "The optimum of the gradient loss: hand jerk, Fig. 3": results/loss_optimum/hand-jerk-fig3/table.md
      - "The optimum of the gradient loss: torque seen, 100 random": results/loss_optimum/torque-seen-random100/table.md
      - "The optimum of the gradient loss: human-like, 100 random": results/loss_optimum/human-like-random100/table.md
      - "The optimum of the gradient loss: hand jerk, 100 random": results/loss_optimum/hand-jerk-random100/table.md
      - "The optimum of the gradient loss: GRU, hand jerk, 100 random": results/loss_optimum/gru-hand-jerk-seed0-random100/table.md
      - "The optimum of the gradient loss: GRU seed 1, hand jerk, 100 random": results/loss_optimum/gru-hand-jerk-seed1-random100/table.md
      - "The optimum of the gradient loss: GRU seed 2, hand jerk, 100 random": results/loss_optimum/gru-hand-jerk-seed2-random100/table.md
      - "The optimum of the gradient loss: effort through the 30 + 40 ms actuator, 100 random": results/loss_optimum/effort-cascade-random100/table.md
      - "The optimum of the gradient loss: effort through the 40 ms lag, 100 random": results/loss_optimum/effort-lag-random100/table.md
      - "The optimum of the gradient loss: torque change through the 30 + 40 ms actuator, 100 random": results/loss_optimum/torque-change-cascade-w1-random100/table.md
      - "The optimum of the gradient loss: GRU goal-1 Fitts seed 10": results/loss_optimum/gru-goal1-fitts-time/seed10/table.md
      - "The optimum of the gradient loss: GRU goal-2 screen seed 0": results/loss_optimum/gru-goal2-screen/seed0/table.md
      - "The optimum of the gradient loss: GRU goal 1 trained to a plateau, seed 20": results/loss_optimum/gru-goal1-converged/seed20/table.md
      - "The optimum of the gradient loss: GRU goal-2 torque change 100, seed 0": results/loss_optimum/gru-goal2-torque-change/w100-seed0/table.md
  - Baselines (Stable-Baselines3): baselines.md
  - "Gradient through the arm": gradient.md
  - "Results: seed 0":
      - Report: results/seed0/report.md
      - Learned reaches and human models: results/seed0/compare/compare.md
  - API reference:
      - Train and evaluate: api/index.md
      - Config: api/config.md
      - Policy and reaches: api/policy.md
      - Gymnasium environment: api/envs.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

markdown_extensions:
  - tables          # also in docstrings: the environment's spaces are Markdown tables
  - admonition
  - toc:
      permalink: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            # The heading is the name alone; the signature, with its annotations, in a block below it
            # (inline, the environment's heading wrapped over four lines), laid out by ruff (the docs extra).
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            line_length: 88
