"""The pipeline layer: whole episodes, training, evaluation and pictures, above backends and the benchmark."""
