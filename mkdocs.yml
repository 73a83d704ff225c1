site_name: fastslam-gwi
site_description: A Gymnasium landmark-SLAM environment and vectorised FastSLAM estimators built from Gaussian weighted integral rules.
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Tutorials:
      - The environment (gym.make): tutorials/environment.md
      - Your own estimator: tutorials/plugin-estimator.md
      - The paper's comparison: tutorials/comparison.md
      - Real data: tutorials/real-data.md
  - API reference:
      - slam_env: api/slam_env.md
      - slam_env.datasets: api/datasets.md
      - agents: api/agents.md
      - agents.fastslam: api/fastslam.md
      - agents.gwi: api/gwi.md
      - agents.reference: api/reference.md
      - agents.experiment: api/experiment.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - toc:
      permalink: true
