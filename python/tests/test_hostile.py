"""Hostile arguments to the Python module (issue 48): each was accepted or crashed on main."""

import unittest

import numpy as np

import slampost


class HostileArgumentsTest(unittest.TestCase):
    def test_threads_beyond_the_cap_are_refused(self):
        c = slampost.Cloud(np.random.default_rng(1).uniform(size=(200, 3)))
        with self.assertRaises(slampost.ParameterError) as e:
            slampost.filter("statistical", c, threads=100000)  # segfaulted
        self.assertIn("1024", str(e.exception))
        np.testing.assert_array_equal(slampost.filter("statistical", c, threads=1024).kept,
                                      slampost.filter("statistical", c, threads=1).kept)

    def test_clouds_take_real_numbers_only(self):
        for bad in (np.array([["1", "2", "3"]] * 4), np.zeros((4, 3), complex) + 1j,
                    np.array([[object()] * 3] * 4, dtype=object)):
            with self.assertRaises(slampost.ParameterError) as e:
                slampost.Cloud(bad)
            self.assertIn("real numeric array", str(e.exception))
        with self.assertRaises(slampost.ParameterError):
            slampost.Cloud(np.zeros((4, 3)), colors=np.array([["1", "2", "3"]] * 4))
        self.assertEqual(len(slampost.Cloud(np.zeros((4, 3), np.int32))), 4)


if __name__ == "__main__":
    unittest.main()
