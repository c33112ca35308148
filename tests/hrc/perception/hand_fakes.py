"""Test doubles of the hand tracker's tests: a LiteRT interpreter answering fixed tensors."""

from __future__ import annotations

import numpy as np


class FakeInterpreter:
    """The LiteRT calls the detector makes, answering with fixed tensors."""

    def __init__(self, inputs, outputs):
        self.inputs, self.outputs, self.given = inputs, outputs, {}

    def get_input_details(self):
        return [{"index": 0, "shape": np.array(shape)} for shape in self.inputs]

    def get_output_details(self):
        return [{"index": i + 1, "name": name, "shape": np.array(value.shape)}
                for i, (name, value) in enumerate(self.outputs.items())]  # fmt: skip

    def set_tensor(self, index, value):
        self.given[index] = value

    def invoke(self):
        pass

    def get_tensor(self, index):
        return list(self.outputs.values())[index - 1]
