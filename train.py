print("train.py placeholder")
