"""
Names of the files of a solution directory and what each holds.

`SOLUTION_FILES` is the list `storage.save` writes from, which `solve --help` prints and
docs/files.md describes.

A module of names only (no imports), so that the command line's help needs nothing heavy.
"""

SUMMARY_FILE = 'summary.json'
PROFILE_FILE = 'profile.csv'
SWITCHING_FILE = 'switching.csv'
SPEC_FILE = 'spec.yaml'
COSTATES_FILE = 'costates.json'
OEM_FILE = 'trajectory.oem'
OEM_XML_FILE = 'trajectory.oem.xml'
OCM_FILE = 'trajectory.ocm'
OCM_XML_FILE = 'trajectory.ocm.xml'

CCSDS_FILES = (
    (OEM_FILE, 'oem', 'kvn'), (OEM_XML_FILE, 'oem', 'xml'),
    (OCM_FILE, 'ocm', 'kvn'), (OCM_XML_FILE, 'ocm', 'xml'),
)
"""The CCSDS messages of a solution: (file name, message, format), in the order written."""

SOLUTION_FILES = (
    (SPEC_FILE, 'the request as solved'),
    (SUMMARY_FILE, 'the summary, as solve --json prints it'),
    (PROFILE_FILE, 'the history sampled every degree of K'),
    (SWITCHING_FILE, 'fuel-optimal only: the switching function sampled in s'),
    (OEM_FILE, 'CCSDS OEM, KVN'),
    (OEM_XML_FILE, 'CCSDS OEM, XML'),
    (OCM_FILE, 'CCSDS OCM with the thrust, KVN'),
    (OCM_XML_FILE, 'CCSDS OCM with the thrust, XML'),
    (COSTATES_FILE, 'what a warm start needs'),
)
"""Every file `storage.save` writes, in the order written, with what it holds."""
